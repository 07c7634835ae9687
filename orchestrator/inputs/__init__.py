"""What users give: scenario files (TOML) and their validation."""
