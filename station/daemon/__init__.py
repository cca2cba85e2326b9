"""The running station's processes: the supervisor and its job dispatcher, the durable job
queue, the sweep orchestrator, the workers and their delivery, the driver processes and the
device factory they are built by."""
