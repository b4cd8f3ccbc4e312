"""The design procedure: the sequential decentralized design, its retuning over a model set, the report."""
