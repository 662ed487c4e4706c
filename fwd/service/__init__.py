"""The service around the pipeline: configuration, systemd notification, logging."""
