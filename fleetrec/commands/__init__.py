"""Sub-commands of the fleetrec command line, one module each."""
