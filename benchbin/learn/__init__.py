"""GQ-CNN in PyTorch: the 2017 network, fast inference, training and fine-tuning, model cards."""
