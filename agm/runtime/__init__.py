"""The AGM loop over Zenoh: session configuration, settings files, the agent
SDK, the executive's state machine and its journal, and the launcher.

Only ``config``, ``node``, ``agent``, ``tools`` and the services import zenoh; ``settings``,
``journal``, ``executive``, ``planning``, ``service`` and ``launcher`` are transport-free.
"""
