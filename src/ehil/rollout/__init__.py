"""Closed-loop pours in the pouring world: one trial (``trial``: a runtime drives the world
from its frames, with the decisions and a video), and the command line (``pour``)."""
