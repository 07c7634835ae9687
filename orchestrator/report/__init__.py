"""What a run gives back: metrics, figures and the result files."""
