"""The offline build of the policy library and the rating database (SPEC IV-B, IV-C)."""
