"""TLTL: syntax, parser, printer and quantitative semantics."""
