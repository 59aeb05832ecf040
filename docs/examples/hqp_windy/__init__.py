"""An hqp plug-in: a wall geometry, a task type keeping a robot off it, a world with wind (``docs/architecture.md``)."""
