"""Flight logs in PX4's ULog format: topic registry, pure encoder, background writer, SDLOG policy
(docs/logs.md)."""
