"""``servo-sim lab``: a local web page to pick a scenario, turn the gains and watch the loop."""
