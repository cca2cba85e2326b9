"""The operator's web console (`station console --web`): the station's state, live cameras,
scans started and followed, and each delivered scan's before/after, page and mesh."""
