"""Celery tasks that run rubble simulations in the background, see issue 'Service and worker'."""
