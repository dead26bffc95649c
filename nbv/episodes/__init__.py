"""Running episodes: the views offered and captured (``acquisition``), one episode and the worker
pool that runs many (``episode``), a run's settings and its config.json (``run_config``,
``config_file``), and the exact replay of recorded decisions (``decisions``)."""
