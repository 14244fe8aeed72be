"""farm/renderers."""
