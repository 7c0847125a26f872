"""The AGM loop over Zenoh, reusable by any robot: the wire protocol (``protocol``) and the
other messages that cross components (``messages``), session configuration, settings files,
the agent SDK, the journal, the launcher, plan/verify requests and the operator tools.

Only ``config``, ``node``, ``agent``, ``tools`` and the services import zenoh; ``protocol``,
``messages``, ``settings``, ``journal``, ``planning``, ``service`` and ``launcher`` are
transport-free.  The components themselves live in ``services/``.
"""
