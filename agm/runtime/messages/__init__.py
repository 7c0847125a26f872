"""Messages that cross components besides the AGM protocol's: what a robot body (the SAPIEN
sim or a real base) publishes and takes (``body``: point clouds, motion commands, state,
ground truth), and what perception reports (``percept``).  Producers and consumers import
them from here, so no component imports another."""
