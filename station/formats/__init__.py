"""The station's files (docs/formats.md): scan bundles and sweep recordings, read and written,
the delivered BagIt bag, and folders sent as one message payload."""
