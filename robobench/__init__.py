"""robobench: a benchmark harness comparing NLP solvers on robotics problems."""

__version__ = "0.1.0"
