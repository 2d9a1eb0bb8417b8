"""The model layer: the scene file read and checked, the Model and State, the effects a scene calls for."""
