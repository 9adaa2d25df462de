"""The recommender (kNN over the rating matrix) and the strategies: pure numpy, no I/O."""
