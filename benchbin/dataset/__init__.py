"""Training datasets: Dex-Net 2.0 (singulated) and Dex-Net 2.1 (heap rollouts), sharded storage and reader."""
