"""`station calibrate`: the video pair and the still camera from images of a board."""
