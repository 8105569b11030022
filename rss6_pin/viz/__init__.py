"""Pictures of the machine: meshcat scenes, the self-contained page, replays, the live view, and headless
Chromium for screenshots and browser checks."""
