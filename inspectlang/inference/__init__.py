"""Goal inference: sequential importance sampling with an attribution prior."""
