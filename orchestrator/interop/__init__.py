"""Other tools: SSP 1.0 and OSP export, and reading SSP files back."""
