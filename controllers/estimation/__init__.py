"""What controllers estimate online: the rotors' lag, the loop delay and the state ahead of it."""
