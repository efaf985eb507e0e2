"""The published dataset layout, its file formats, and the Dataset / DataModule that read it."""
