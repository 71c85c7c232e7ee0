"""What is computed around a solve: capacity, savings against baselines, closed loop."""
