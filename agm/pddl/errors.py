"""What the PDDL export refuses."""


class UnsupportedFeature(ValueError):
    """The grammar uses something this compiler cannot express in PDDL."""
