"""The networks (torch): the sketch VAE and the two denoisers. Importing this package
imports torch and diffusers, so nothing on a light path (CLI start-up, Blender add-on
registration) may import it at module level."""
