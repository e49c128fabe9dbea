"""Task modules: arena, spawn, sensors, fitness and defaults of each environment."""
