"""The LightningModule: multi-view InfoNCE, (A)SAM around AdamW, cosine schedule, checkpoints."""
