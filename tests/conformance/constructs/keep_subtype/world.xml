<AGMModel>
	<symbol id="1" type="tb" x="100" y="0" />
</AGMModel>
