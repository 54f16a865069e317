"""The ``lerobot-equicontact`` command line."""
