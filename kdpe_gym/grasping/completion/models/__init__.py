"""The completion networks: HyperCompletion (the thesis' method) and the Varley and USN voxel
baselines. Each module holds one model and its config dataclass."""
