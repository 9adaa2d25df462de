"""The paper's experiment: strategies on held-out rooms, regret curves, Table I."""
