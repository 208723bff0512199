"""The bundled software-in-the-loop vessel: a plant with its own truth and a world around it."""
