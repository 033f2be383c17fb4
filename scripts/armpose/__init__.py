"""armpose host tools: the float64 estimator twin, the session simulator and the evaluation."""
