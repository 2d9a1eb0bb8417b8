"""The lessons layer: the force method, influence lines, loads at speed, member loss, exercises."""
