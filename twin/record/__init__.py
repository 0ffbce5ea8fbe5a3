"""Run records: the telemetry stream, the measurement journal, Rerun recordings, summaries."""
