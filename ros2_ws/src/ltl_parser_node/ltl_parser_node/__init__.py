"""Weakly supervised semantic parser from English instructions to LTL, with training, evaluation
and the no-LTL baseline."""
