"""The personalized-retrieval env family (``kdpe_gym/PersonalizedRetrieval-v0``)."""
