"""model_error"""
