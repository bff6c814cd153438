"""The ground station's HTTP routes, one router per resource (``meta``, ``images``, ``alarms``,
``incidents``, ``uavs``, ``events``, ``exports``); shared dependencies (auth, rate limits) in
:mod:`.deps`. :func:`firesight.gcs.server.create_app` mounts them."""
