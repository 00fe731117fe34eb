# torchrl's CSVLogger: one csv per metric under <run dir>/csv/.
backend: csv
