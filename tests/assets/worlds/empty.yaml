# malformed world: empty (only comments)
