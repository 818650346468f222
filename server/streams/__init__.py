"""Live streams as job sources: the allow list, the stream endpoint's jobs."""
