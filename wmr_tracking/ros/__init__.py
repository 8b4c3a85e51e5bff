"""What the four nodes share: parameters from config dataclasses, messages, the main loop."""
