"""The benchmark suite of the project (``servo-sim bench``, ``make bench``); see README.md."""
