"""Reading and writing scan folders and stage artifacts."""
