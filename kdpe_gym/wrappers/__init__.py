"""Policy wrappers: population samplers joined with selectors (DP, KDPE, Tr-KDPE, KDPE-OOD)."""
