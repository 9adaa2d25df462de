"""The paper's experiment: strategies on held-out rooms, regret curves, Table I."""

DEFAULT_STRATEGIES = "random,ucb,recommender,neo,thompson,latent,gaussian,mixture"
"""What ``fleetrec evaluate`` runs by default (here, so that ``--help`` imports no SciPy)."""
