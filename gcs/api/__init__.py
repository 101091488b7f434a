"""The REST/WebSocket API: response models (`models`), command bodies (`bodies`), routes per resource."""
