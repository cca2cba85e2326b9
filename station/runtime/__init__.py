"""The lowest layer of the station, shared by every process, the drivers and the simulator:
the home directory and endpoints, the configuration, messages and sockets, the lifecycle of a
long-running process, files written atomically, and the log of unexpected errors."""
