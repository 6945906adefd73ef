"""From formulas to finite state predicate automata (FSPA)."""
