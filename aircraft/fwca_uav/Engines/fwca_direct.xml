<?xml version="1.0"?>
<direct name="fwca_direct">
</direct>
