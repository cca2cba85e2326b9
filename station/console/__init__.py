"""The operator's side of a running station: start and stop it, ask its status, start and
follow scans, the interactive console, and the demo."""
