# Executables that link the library the way a robot's real-time process does.
