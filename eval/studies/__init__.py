"""The offline analyses behind the docs' numbers: the flight atlas, replays and
probes of the thesis's runs, the checks on the real recordings, the sensor
validation, the people fit and synthetic scenes. Nothing here runs in an episode."""
