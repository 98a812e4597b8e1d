"""What the layers agree on, declared once: the agent protocol, observation keys, rates, layouts.

Everything here is small and imports nothing heavy, so every layer (envs, datasets, policies,
wrappers, benchmark) can import it.
"""
